"""The closed loop: plant and controller stepped together, the firmware in the loop, tuning and simulated ranges."""
