"""Dynamics: the continuous flow (ABA and its derivatives), its discretizations ``x[k+1] = F(x[k], u[k])`` with exact Jacobians, and hybrid (legged) systems."""
