"""emulators/wam_puck."""
