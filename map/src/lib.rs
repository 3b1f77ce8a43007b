//! Bird's-eye-view COT maps (paper §III-G heuristic merger) and energy-optimal A* planning.
