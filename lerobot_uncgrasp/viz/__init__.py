"""Watching the cell learn: the live view in Rerun, LeRobot's visualiser (`live_view`). Nothing else in
the project imports this package unless `--display_data=true` asks for it, so a run without it never
imports Rerun."""
