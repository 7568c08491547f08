"""LAMMPS input templates (Jinja2), shipped inside the wheel as ``lmpgran.templates``."""
