"""The paper's evaluation: task success rate against the number of PCs.

Evaluation demonstrations are approximated by each synergy (schedule) with each
number of PCs (:mod:`synergies.approximation`), replayed in the MuJoCo scene of their
task, and the task detector says whether they succeeded (:mod:`app.sim`).
"""
