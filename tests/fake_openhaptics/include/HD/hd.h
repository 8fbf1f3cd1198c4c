/* A stand-in for the subset of OpenHaptics' HD API that rtms's `openhaptics` driver
 * uses: same names and signatures, so the driver compiles against it unchanged. The
 * implementation (fake_hd.cpp) records every call and runs the scheduled servo
 * callbacks only when a test ticks it, so the tests are deterministic. Not OpenHaptics
 * code; numeric values of the constants are this fake's own. */
#ifndef RTMS_FAKE_HD_H
#define RTMS_FAKE_HD_H

#ifdef __cplusplus
extern "C" {
#endif

typedef unsigned int HHD;
typedef unsigned int HDenum;
typedef unsigned int HDerror;
typedef unsigned short HDushort;
typedef unsigned long HDSchedulerHandle;
typedef const char* HDstring;
typedef double HDdouble;
typedef int HDint;
typedef unsigned int HDCallbackCode;

typedef struct {
  HDerror errorCode;
  int internalErrorCode;
  HHD hHD;
} HDErrorInfo;

#define HDCALLBACK
typedef HDCallbackCode(HDCALLBACK* HDSchedulerCallback)(void* pUserData);

#define HD_DEFAULT_DEVICE ((HDstring)0)
#define HD_INVALID_HANDLE 0xFFFFFFFF
#define HD_CALLBACK_DONE 0
#define HD_CALLBACK_CONTINUE 1
#define HD_MAX_SCHEDULER_PRIORITY 0xFFFF

#define HD_SUCCESS 0x0000
#define HD_DEVICE_FAULT 0x0100
#define HD_COMM_ERROR 0x0200
#define HD_EXCEEDED_MAX_FORCE 0x0300
#define HD_EXCEEDED_MAX_FORCE_IMPULSE 0x0301
#define HD_EXCEEDED_MAX_VELOCITY 0x0302
#define HD_FORCE_ERROR 0x0303
#define HD_DEVICE_ERROR(e) ((e).errorCode != HD_SUCCESS)

#define HD_FORCE_OUTPUT 0x4000
#define HD_CURRENT_BUTTONS 0x2000
#define HD_CURRENT_JOINT_ANGLES 0x2100
#define HD_CURRENT_GIMBAL_ANGLES 0x2150
#define HD_CURRENT_FORCE 0x2700
#define HD_CURRENT_JOINT_TORQUE 0x2703

HHD hdInitDevice(HDstring pConfigName);
void hdDisableDevice(HHD hHD);
HDErrorInfo hdGetError(void);
void hdEnable(HDenum cap);
void hdDisable(HDenum cap);
void hdBeginFrame(HHD hHD);
void hdEndFrame(HHD hHD);
void hdGetDoublev(HDenum pname, HDdouble* params);
void hdGetIntegerv(HDenum pname, HDint* params);
void hdSetDoublev(HDenum pname, const HDdouble* params);
HDSchedulerHandle hdScheduleAsynchronous(HDSchedulerCallback cb, void* pUserData,
                                         HDushort nPriority);
void hdUnschedule(HDSchedulerHandle handle);
void hdStartScheduler(void);
void hdStopScheduler(void);
void hdSetSchedulerRate(unsigned long nRate);

#ifdef __cplusplus
}
#endif
#endif
