<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile of a wire-sim run's participants (wire_bringup.domains.announce_often):
     each announces itself every 0.2 s instead of every 3 s, so that a participant that missed
     the first answer (wire-sim switch / param, a node started later) hears of it within 0.2 s.
     Everything else stays Fast DDS's default. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="wire_sim_run" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseAnnouncement>
            <sec>0</sec>
            <nanosec>200000000</nanosec>
          </leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
