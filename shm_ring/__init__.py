"""The reflective-memory replacement (thesis 3.3, A.3) on zenoh."""
