"""Plant models in C and the build that turns them into FMUs (FMI 2.0 / 3.0 co-simulation)."""
