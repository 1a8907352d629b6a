<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS participant profile of the SIL runs and tests (vortex-sil sets
     FASTRTPS_DEFAULT_PROFILES_FILE to this file unless the user set it).
     Faster discovery on one machine: participants announce themselves 20 times 50 ms apart at
     start-up and then every 250 ms (defaults: 5 times 100 ms apart, then every 3 s). With the
     defaults, a participant that missed another's first announcements waits up to 3 s for the
     next one (docs/design.md, "rclpy and Fast DDS"); with this, the graph of a SIL run is
     connected within about a second. Transports and locators are untouched:
     ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST still keeps everything on loopback. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="vortex_fast_discovery" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseAnnouncement><sec>0</sec><nanosec>250000000</nanosec></leaseAnnouncement>
          <initialAnnouncements><count>20</count><period><sec>0</sec><nanosec>50000000</nanosec></period></initialAnnouncements>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
  <!-- Writers announce what they hold every 100 ms (default: every 3 s), so a message a loaded
       reader missed (a full shared-memory port drops it) is sent again within about 0.1 s,
       while the writer still keeps it: at 30x real time a stream's 1000-message history lasts
       0.6 s, less than the default 3 s between heartbeats. -->
  <data_writer profile_name="vortex_fast_repair" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
