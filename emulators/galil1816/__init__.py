"""emulators/galil1816."""
