"""Monte-Carlo campaigns over a plant's uncertainty (`cfgen robust`).

    loop.py     the campaign library of a folder: its controller's own C with the spec's plant
                (parameters, f scale, noise, delay, offsets and disturbance as runtime data)
    worker.py   runs rows of drawn plants through a loaded library (numpy and ctypes only: what a
                Dask worker needs)
    stats.py    the Wilson interval and the percentiles
    run.py      draws the plants, spreads them over threads or a Dask cluster, gathers the results
    report.py   the summary, its JSON, text and figures
"""
