"""The console's views, one per tab: presets, run, tuning, health."""
