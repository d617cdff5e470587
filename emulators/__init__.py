"""Device-side programs (the hardware, when there is none) and the plant they sit on."""
