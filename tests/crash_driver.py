"""Run one checkpointing experiment in this process (the crash-safety tests SIGKILL it mid-run).

    python crash_driver.py {ppo|dsprites} OUT

Prints ``{"updates": n}``, the number of optimisation steps this process did, at the end.
"""

import json
import sys
from pathlib import Path

from thesis_rl.representation.generative import training
from thesis_rl.repro import runners
from thesis_rl.rl.ppo import runner

N_UPDATES = {"ppo": 30, "dsprites": 40}
PARAMS = {
    "ppo": {
        "env_id": "Pendulum-v1",
        "scale": "smoke",
        "total_steps": 256 * N_UPDATES["ppo"],
        "horizon": 256,
        "minibatch_size": 64,
        "update_epochs": 2,
        "checkpoint_every": 1,
    },
    "dsprites": {
        "setting": "vae_beta1",  # runners.run_dsprites starts from a named setting
        "model": "vae",
        "scale": "smoke",
        "total_steps": N_UPDATES["dsprites"],
        "minibatch_size": 8,
        "log_every": 1,
        "checkpoint_every": 2,
    },
}


def main(kind: str, out: str) -> None:
    calls = {"n": 0}

    def counted(fn):
        def wrapper(*a, **k):
            calls["n"] += 1
            return fn(*a, **k)

        return wrapper

    if kind == "ppo":
        runner.ppo_update = counted(runner.ppo_update)  # the update the Runner calls
        runners.run_ppo(PARAMS[kind], 0, Path(out))
    else:
        training.vae_step = counted(training.vae_step)  # the step train() calls
        runners.run_dsprites(PARAMS[kind], 0, Path(out))
    print(json.dumps({"updates": calls["n"]}))


if __name__ == "__main__":
    main(*sys.argv[1:])
