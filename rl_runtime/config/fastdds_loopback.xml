<?xml version="1.0" encoding="UTF-8" ?>
<!--
  The Fast DDS profile our scripts and launchers give every process unless the user chose
  ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET or a profile of their own (rl_runtime.isolation).
  ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST alone limits only *automatic* discovery: the UDP
  transport still listens on every interface, so a host naming this one as a static peer
  reaches the run. Here the only transports are shared memory and UDP bound to 127.0.0.1:
  nothing is sent to, or received from, another host. Discovery is unicast to the loopback
  ports of this domain (no multicast), as LOCALHOST does; the range is set to SYSTEM_DEFAULT
  with it, since LOCALHOST would make rmw_fastrtps add a UDP transport on every interface.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>rl_shm</transport_id>
      <type>SHM</type>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>rl_loopback_udp</transport_id>
      <type>UDPv4</type>
      <!-- participants found on this host (LOCALHOST's value): one per process -->
      <maxInitialPeersRange>32</maxInitialPeersRange>
      <interfaceWhiteList>
        <address>127.0.0.1</address>
      </interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="rl_ros2_loopback" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>rl_shm</transport_id>
        <transport_id>rl_loopback_udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
      <builtin>
        <metatrafficUnicastLocatorList>
          <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
        </metatrafficUnicastLocatorList>
        <initialPeersList>
          <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
        </initialPeersList>
      </builtin>
    </rtps>
  </participant>
</profiles>
