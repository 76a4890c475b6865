"""``eldercare demo``: the whole system on one machine, every service a local process.

- :mod:`.site`   the demo's run directory: the scenario it plays, calibrations, the site file;
- :mod:`.procs`  child processes: start, watch, restart like a restart policy, stop cleanly;
- :mod:`.follow` the supervisor's own bus session: alarm events as they arrive;
- :mod:`.run`    the demo itself (what runs, what it prints, when it ends);
- :mod:`.cli`    ``eldercare demo [--scenario NAME] [--dwell S] [--duration S] ...``.

See docs/DEMO.md.
"""
