"""Pure control maths: WAM model on pinocchio, cooperative time-varying impedance law (thesis ch. 2)."""
