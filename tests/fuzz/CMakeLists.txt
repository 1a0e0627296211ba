# The fuzz and stress suite (issue 12), label 'fuzz'.
