//! Training, evaluation and the `cotnav` command line (DESIGN.md §Training, §CLI).
