"""Controllers: the interface, the gain sets, the paper's laws and their registry, the
redundancy projection, the super-twisting conditions, the sensor model."""

from .base import Controller, JointReference
from .gains import Gains, PIDGains, STSMCGains
from .laws import CTSTSMC, FFSTSMC, PIDFF
from .redundancy import redundancy_projection
from .registry import CONTROLLERS, controller_for, make_controller, setup_gains
from .sensors import VELOCITY_ESTIMATORS, SensorModel, Sensors
from .stability import check_super_twisting

__all__ = ["CONTROLLERS", "CTSTSMC", "FFSTSMC", "PIDFF", "VELOCITY_ESTIMATORS", "Controller",
           "Gains", "JointReference", "PIDGains", "STSMCGains", "SensorModel", "Sensors",
           "check_super_twisting", "controller_for", "make_controller", "redundancy_projection",
           "setup_gains"]
