"""Files: run and sweep folders (runfolder), LAMMPS's output files (lammps_output), the dump reader (dump)."""
