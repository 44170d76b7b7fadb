L() { d=$1; shift; OMP_NUM_THREADS=2 /work/main/.venv/bin/lmp -in $d/in.spam -var decks $d -var n 128 -var t_end 190.0 -var dt 0.2 -var threads 2 -var table_file /tmp/ps/lucy.table -log /tmp/ps/lv.lammps -screen none "$@"; grep "Loop time" /tmp/ps/lv.lammps | awk '{print $4}'; }
for r in 1 2 3 4; do
  echo "r$r plain $(L /work/main/lammps_inputs) thermo6 $(L /work/main/lammps_inputs -var thermo_every 6) thermo6-step-only $(L /tmp/ps/decks -var thermo_every 6) thermo6-noflush $(L /tmp/ps/decks_noflush -var thermo_every 6)"
done
