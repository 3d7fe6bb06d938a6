"""Traction control components: anti-slip (stick-slip) protection and i_1q oscillation detection,
sampled digital controllers acting on the torque reference."""
