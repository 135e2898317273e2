"""Analysis of results: landing statistics and gain sensitivities."""
