"""Hardware-in-the-loop bench: analog I/O boards, the virtual board, real-time loop, safety."""
