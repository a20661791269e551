"""Gierlak's position/force control example as blocks: the 2-link arm, the flexible surface,
the two trajectory generators, the neural-network controller and its model-based counterpart."""

from blocks.robot.arm import TwoLinkPlanarArm
from blocks.robot.contact import FlexibleSurface
from blocks.robot.controller import NeuralForcePositionController
from blocks.robot.joint_control import JointPDGravityController, JointSineReference
from blocks.robot.model_based_controller import ModelBasedForcePositionController
from blocks.robot.profiles import SigmoidForceProfile, SigmoidMotionProfile

__all__ = [
    "FlexibleSurface",
    "JointPDGravityController",
    "JointSineReference",
    "ModelBasedForcePositionController",
    "NeuralForcePositionController",
    "SigmoidForceProfile",
    "SigmoidMotionProfile",
    "TwoLinkPlanarArm",
]
