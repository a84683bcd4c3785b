"""The demo: the typed scenario and ``run_demo`` (``run.py``), the mission of phases
(``mission.py``), its recording and figure (``record.py``), and the plan replayed on the
devices (``hardware.py``)."""
