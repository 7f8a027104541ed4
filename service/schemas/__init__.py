"""Pydantic v2 request and response schemas: the single source of validation for the API."""

from .case import (
    FlightSpec,
    ObserversSpec,
    OptimizationRequest,
    OptimizerSpec,
    PlaneSpec,
    SectorSpec,
    TargetSpec,
    VerificationRequest,
)
from .jobs import JobList, JobOut, ResultOut
from .sweeps import ScheduleCreate, ScheduleOut, ScheduleUpdate, SweepOut, SweepRequest
from .vehicle import BladeSpec, PresetVehicle, RotorSpec, VehicleSpec

__all__ = [
    "BladeSpec",
    "FlightSpec",
    "JobList",
    "JobOut",
    "ObserversSpec",
    "OptimizationRequest",
    "OptimizerSpec",
    "PlaneSpec",
    "PresetVehicle",
    "ResultOut",
    "RotorSpec",
    "ScheduleCreate",
    "ScheduleOut",
    "ScheduleUpdate",
    "SectorSpec",
    "SweepOut",
    "SweepRequest",
    "TargetSpec",
    "VehicleSpec",
    "VerificationRequest",
]
