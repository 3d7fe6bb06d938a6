"""python -m experiments.dc_drive_stability [--help]"""
from . import main

main()
