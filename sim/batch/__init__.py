"""Batched closed-loop rollouts: N runs that share a plant model, stepped in lock-step.

The state of a batch is a pair of (nv, N) arrays, one column per run. Eq. (10) and the plant go
through Pinocchio's ``rneaInParallel`` / ``abaInParallel`` over a ``ModelPool``; the plant's
perturbations act column by column with each run's own settings and random streams
(``perturbations``); joint stops and collision monitors keep each run's own records
(``plant``). ``loop.simulate_batch`` is ``armlaws.sim.loop.simulate`` for a batch: every column
equals the single run of the same settings to round-off (tests/lab/test_batch.py). The controller
side (the laws vectorized over the batch) is ``armlaws.ctrl.batch``; grouping experiments into
batches is ``armlaws.lab.batch``.
"""
