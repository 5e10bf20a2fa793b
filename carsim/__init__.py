"""carsim: validate a dynamic-feedback-linearizing car controller in ideal kinematics and MuJoCo."""

__version__ = "0.1.0"
