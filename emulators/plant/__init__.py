"""emulators/plant."""
