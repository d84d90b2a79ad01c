"""The offline pretraining dataset: twin scenes, heuristic labels, a LeRobotDataset (v3)."""
