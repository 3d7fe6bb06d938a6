"""Traction control components: anti-slip protection and oscillation detection."""
