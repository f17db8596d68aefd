<?xml version="1.0" encoding="UTF-8" ?>
<!--
  recorder_fastdds.xml for a run kept on this machine: rl_runtime's config/fastdds_loopback.xml
  (shared memory and UDP bound to 127.0.0.1 only, discovery unicast to loopback) with the
  recorder's 50 ms announcements. The recorder uses it in place of the loopback profile it was
  given; rl_bag/test/test_discovery.py checks that its transports and locators are that
  profile's.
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
      <maxInitialPeersRange>32</maxInitialPeersRange>
      <interfaceWhiteList>
        <address>127.0.0.1</address>
      </interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="rl_bag_recorder_loopback" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>rl_shm</transport_id>
        <transport_id>rl_loopback_udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
      <builtin>
        <discovery_config>
          <leaseAnnouncement><sec>0</sec><nanosec>50000000</nanosec></leaseAnnouncement>
        </discovery_config>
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
