"""The paper's baselines on the same machinery: single-action control, steepest descent and conjugate gradient, box-constrained iLQR."""
