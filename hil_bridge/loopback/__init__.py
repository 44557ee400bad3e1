"""The loopback flight computer: a separate process that flies the simulated glider over real ptys."""
