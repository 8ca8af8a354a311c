<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile of every heli-afsmc process (FASTRTPS_DEFAULT_PROFILES_FILE, set by
     heli_common.ros.rosenv). The builtin flow controllers' sender thread (dds.asyn) busy-waits in
     Fast DDS 2.14 (FlowControllerImpl::run: it spins on writers_interested_in_remove, on a
     writer's mutex try_lock and on a failed delivery, without sleeping or yielding). A paced
     node runs on SCHED_FIFO and its threads inherit that policy: this one must not, or it keeps
     the core from the very thread it waits for. On the default scheduler it is preempted by
     that thread at once. See heli_common/scheduling.py. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <participant profile_name="heli_afsmc" is_default_profile="true">
      <rtps>
        <builtin_controllers_sender_thread>
          <scheduling_policy>0</scheduling_policy>
          <priority>0</priority>
        </builtin_controllers_sender_thread>
      </rtps>
    </participant>
  </profiles>
</dds>
