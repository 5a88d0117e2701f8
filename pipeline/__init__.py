"""Learn robot behaviours from recorded sensor logs."""
