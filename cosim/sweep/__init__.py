"""Sample-period sweeps: the sampled-loop model and parallel co-simulation runs on Dask.

=====================  ================================================================
``model``              the python-control model of the sampled loop (``cosim predict``)
``spec``               sweep files: base scenario, ``[set]``, ``[grid]``, ``[[points]]``
``runner``             one point per Dask task; the embedded or an external cluster
``metrics``            settling time, overshoot, peak joint rate of one run
``results``            the result table (results.csv), with the model's prediction
``plots``, ``report``  figures against the period and sweep.md
``run``                the whole ``cosim sweep``
=====================  ================================================================

See docs/sweeps.md. Importing this package loads none of Dask, matplotlib or MuJoCo.
"""
