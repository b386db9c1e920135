<?xml version="1.0" encoding="UTF-8" ?>
<!--
  A Fast DDS profile (FASTRTPS_DEFAULT_PROFILES_FILE=<this file>; the suite gives it to its observer
  processes, stiffness_estimator, arm_markers and the recorder, observer_transport:=udp): a process
  started with it takes its user data (topics, services) over UDP on 127.0.0.1, not through a
  shared-memory port.

  rmw_fastrtps (Jazzy) builds the transports itself under ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
  (shared memory and UDPv4; a transport set here is ignored), but a participant's locator lists are
  kept. A reader whose participant announces UDP locators only is written to with sendto(), which
  waits on no lock of the reader's process: a shared-memory port is a mutex shared with the reader's
  process, without priority inheritance, that a 1 kHz writer waited on for milliseconds, and opening
  the port of a reader process that joined could wait 333 ms (docs/soak.md). Readers in the same
  process are served in-process, as before. The readers' locators decide: give it to the processes
  that read the loop's topics and are no part of it. In the soak with it in every process the
  parameter flood cost the loop more than shared memory did (docs/soak.md); for the observers only, it
  measured better. For loopback-only use (the address); on a robot whose
  nodes talk across machines, list the machine's interface here instead.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="compliant_arm_udp_loopback" is_default_profile="true">
    <rtps>
      <defaultUnicastLocatorList>
        <locator>
          <udpv4>
            <address>127.0.0.1</address>
          </udpv4>
        </locator>
      </defaultUnicastLocatorList>
    </rtps>
  </participant>
</profiles>
