"""Pure control maths: WAM model (pinocchio) and the cooperative time-varying impedance law."""
