<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile of every heli-afsmc process (FASTRTPS_DEFAULT_PROFILES_FILE, set by
     heli_common.ros.rosenv). The builtin flow controllers' sender thread (dds.asyn) busy-waits in
     Fast DDS 2.14 (FlowControllerImpl::run: it spins on writers_interested_in_remove, on a
     writer's mutex try_lock and on a failed delivery, without sleeping or yielding). A paced
     node runs on SCHED_FIFO and its threads inherit that policy: this one must not, or it keeps
     the core from the very thread it waits for. On the default scheduler it is preempted by
     that thread at once. See heli_common/scheduling.py.
     Participants announce themselves every 0.5 s (Fast DDS's default: 3 s): a busy participant
     answers a newcomer by its next announcement, so a new process lists a running graph within
     about a second (the domain probe of fly and up, heli_afsmc/rosjobs.py DOMAIN_PROBE_S). The
     lease stays at its default 20 s. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <participant profile_name="heli_afsmc" is_default_profile="true">
      <rtps>
        <builtin_controllers_sender_thread>
          <scheduling_policy>0</scheduling_policy>
          <priority>0</priority>
        </builtin_controllers_sender_thread>
        <builtin>
          <discovery_config>
            <leaseAnnouncement>
              <sec>0</sec>
              <nanosec>500000000</nanosec>
            </leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
