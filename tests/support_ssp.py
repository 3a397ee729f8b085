"""The drivetrain SSD of the SSP tests: a gain ``drive`` (u -> y, k = 2) and an integrator
``body`` (u -> x) in one system, with the parts that differ from test to test as arguments."""

from __future__ import annotations

_HEAD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="%(name)s"
  xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
  xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
  xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">
  <ssd:System name="root">
%(bindings)s
    <ssd:Elements>
      <ssd:Component name="drive" %(drive)s>
        <ssd:Connectors>
          <ssd:Connector name="u" kind="input"><ssc:Real unit="rad/s"/></ssd:Connector>
          <ssd:Connector name="y" kind="output"><ssc:Real unit="rad/s"/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>
          <ssv:ParameterSet version="1.0" name="drive"><ssv:Parameters>
            <ssv:Parameter name="k"><ssv:Real value="2"/></ssv:Parameter>
          </ssv:Parameters></ssv:ParameterSet>
        </ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="body" %(body)s>
        <ssd:Connectors>
          <ssd:Connector name="u" kind="input"><ssc:Real unit="rad/s"/></ssd:Connector>
          <ssd:Connector name="x" kind="output"><ssc:Real unit="rad"/></ssd:Connector>
        </ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
%(connection)s
    </ssd:Connections>
  </ssd:System>
  <ssd:Units>
    <ssc:Unit name="deg"><ssc:BaseUnit rad="1" factor="0.017453292519943295"/></ssc:Unit>
  </ssd:Units>
</ssd:SystemStructureDescription>
"""


def drivetrain_ssd(name: str, bindings: str, drive: str, body: str, connection: str) -> str:
    """The SSD text: ``bindings`` the system's ParameterBindings element (indented), ``drive``
    and ``body`` the attributes after each component's name, ``connection`` its Connection
    element (indented). A ``%`` in the arguments stays for the caller to fill."""
    return _HEAD % {"name": name, "bindings": bindings, "drive": drive, "body": body,
                    "connection": connection}
