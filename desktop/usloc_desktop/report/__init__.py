"""Figures and tables: matplotlib plots of campaigns and plans, and the paper's own figures."""
