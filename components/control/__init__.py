"""Traction control: sampled (digital) controllers that act on the torque
reference of a drive, such as the stick-slip (anti-slip) protection."""
