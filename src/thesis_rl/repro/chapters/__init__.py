"""What each chapter of the book computes besides the thesis's methods: loading its stored runs,
building its tables and figures, assembling and recording its claims, and the numbers its prose
quotes. One module per page, named after it (``policy_gradients`` for
``book/02b_policy_gradients.md``), or a few for a long page (``confidence``,
``confidence_gates``, ``confidence_table31``, ``confidence_tables`` and ``confidence_figures``
for Chapter 3; ``dsprites`` and ``dsprites_claims`` for Chapter 4.1; ``carracing`` and its
``_probes``, ``_grid``, ``_ppo``, ``_checks``, ``_figures`` and ``_claims`` for Chapter 4.2);
the page keeps the code that teaches and calls these in one line each. Nothing else in the
library imports them, except that Chapter 4.2's §4.4 reads the dSprites scores as Chapter 4.1
does (``dsprites.metric_runs``)."""
