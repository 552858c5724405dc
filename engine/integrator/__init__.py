"""The hand-written Runge-Kutta-Fehlberg 4(5) integrator and its step-size controller."""
