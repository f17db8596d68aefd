<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile the recorder uses unless one is configured already. A participant that
  exists before the others is otherwise found only at its next periodic announcement (3 s by
  default), long after a lock-step run started at full speed; announcing every 50 ms lets every
  node started after the recorder find it before that node publishes anything.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="rl_bag_recorder" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseAnnouncement><sec>0</sec><nanosec>50000000</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
