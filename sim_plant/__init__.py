"""The bundled plant: longitudinal fixed-wing dynamics with ground contact, and its
PX4-like shell."""
