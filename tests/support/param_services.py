"""What `ros2 param describe / get / set` do, through a test probe's service clients."""

from __future__ import annotations

from typing import Any

from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rcl_interfaces.srv import DescribeParameters, GetParameters, SetParameters
from rclpy.parameter import Parameter, parameter_value_to_python


def describe(ros, node: str, *names: str) -> dict[str, ParameterDescriptor]:
    res = ros.call(DescribeParameters, f"/{node}/describe_parameters",
                   DescribeParameters.Request(names=list(names)))
    return {d.name: d for d in res.descriptors}


def get(ros, node: str, *names: str) -> dict[str, Any]:
    res = ros.call(GetParameters, f"/{node}/get_parameters", GetParameters.Request(names=list(names)))
    return {n: parameter_value_to_python(v) for n, v in zip(names, res.values)}


def set_one(ros, node: str, name: str, value: Any) -> SetParametersResult:
    req = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
    return ros.call(SetParameters, f"/{node}/set_parameters", req).results[0]
