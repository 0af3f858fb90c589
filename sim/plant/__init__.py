"""The reference plant: stage, hysteresis, creep, temperature, load cell, signal chain; its scenarios."""
