# Pages in the thesis's order. File names sort in reading order on purpose:
# Sphinx executes notebooks in sorted order, and the scorecard (06b) must run
# after every chapter that records claims.
format: jb-book
root: book/00_preface
parts:
  - caption: The thesis
    chapters:
      - file: book/01_introduction
      - file: book/02_background
        sections:
          - file: book/02b_policy_gradients
          - file: book/02c_generative
      - file: book/03_confidence
      - file: book/04_disentanglement
        sections:
          - file: book/04a_dsprites
          - file: book/04b_carracing
      - file: book/05_future
        sections:
          - file: book/05a_entropy_lr
      - file: book/06_conclusion
        sections:
          - file: book/06b_scorecard
  - caption: Back matter
    chapters:
      - file: book/references
      - file: book/api
      - file: book/running
      - file: book/exec_status
