"""The cell as data: its spec (bin, camera, cup, limits; `spec`), the metric workspace grid and the
(alpha, beta) <-> approach-direction convention (`workspace`). Nothing here imports a simulator or a driver."""
