"""barc-bench."""
