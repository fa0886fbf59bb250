<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile for every graspnet_ros process (env.sh and the launchers set
     FASTRTPS_DEFAULT_PROFILES_FILE to this file unless it is already set).
     A 640x480 cloud is about 3.7 MB: with the default 0.5 MB shared-memory segment it
     travels as UDP fragments over loopback, and best-effort (sensor-data) readers lost
     three clouds in four here. A 16 MB segment carried it whole (measured: 30 -> 90 of 123
     received), but not a 1280x720 colour cloud (x, y, z, rgb padded to 32 bytes a point:
     29.5 MB): with two busy cores 7 of 15 arrived. A 64 MiB segment holds two such clouds:
     15 of 15 (32 MiB: 10 of 10, no room for a second in flight);
     tests/ros_common/test_cloud_transport.py checks 5 of 5. Cost: one segment per process
     in /dev/shm (tmpfs, resident as it is written): 64 MiB each, e.g. 5 nodes 320 MiB; a
     container needs /dev/shm larger than that (docker's default is 64 MB: pass
     shm-size=512m). UDP stays enabled for anything the shared memory cannot reach. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>shm_64mb</transport_id>
      <type>SHM</type>
      <segment_size>67108864</segment_size>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="graspnet_ros_participant" is_default_profile="true">
    <rtps>
      <userTransports><transport_id>shm_64mb</transport_id></userTransports>
      <useBuiltinTransports>true</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
