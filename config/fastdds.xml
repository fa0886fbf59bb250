<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile for every graspnet_ros process (env.sh and the launchers set
     FASTRTPS_DEFAULT_PROFILES_FILE to this file unless it is already set).
     A 640x480 cloud is about 3.7 MB: with the default 0.5 MB shared-memory segment it
     travels as UDP fragments over loopback, and best-effort (sensor-data) readers lost
     three clouds in four here. A 16 MB segment carries it whole (measured: 30 -> 90 of 123
     received). UDP stays enabled for anything the shared memory cannot reach. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>shm_16mb</transport_id>
      <type>SHM</type>
      <segment_size>16777216</segment_size>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="graspnet_ros_participant" is_default_profile="true">
    <rtps>
      <userTransports><transport_id>shm_16mb</transport_id></userTransports>
      <useBuiltinTransports>true</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
