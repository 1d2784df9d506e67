"""Unsteady aerodynamics of thin aerofoils: Theodorsen, indicial functions, strip theory."""
