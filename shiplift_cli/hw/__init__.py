"""Device drivers and their simulated twins (the only place besides io that touches ports and clocks)."""
