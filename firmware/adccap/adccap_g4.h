/* STM32G474 register layer (RM0440): ADC1 on TIM2 TRGO, DMA2 channel 5 via DMAMUX (the
 * channel MicroPython's dma.c names for ADC1 and leaves unused). */
#ifndef USLOC_ADCCAP_G4_H
#define USLOC_ADCCAP_G4_H

#include "adccap_core.h"
#include "adccap_regs.h"

typedef struct {
    ADCCAP_REG CR, ICSCR, CFGR, PLLCFGR, RESERVED0[2], CIER, CIFR, CICR, RESERVED1, AHB1RSTR,
        AHB2RSTR, AHB3RSTR, RESERVED2, APB1RSTR1, APB1RSTR2, APB2RSTR, RESERVED3, AHB1ENR,
        AHB2ENR, AHB3ENR, RESERVED4, APB1ENR1, APB1ENR2, APB2ENR;
} adccap_g4_rcc_t;
typedef struct {
    ADCCAP_REG ISR, IER, CR, CFGR, CFGR2, SMPR1, SMPR2, RESERVED0, TR1, TR2, TR3, RESERVED1,
        SQR1, SQR2, SQR3, SQR4, DR;
} adccap_g4_adc_t;
typedef struct {
    ADCCAP_REG CSR, RESERVED, CCR, CDR;
} adccap_g4_adc_common_t;
typedef struct {
    ADCCAP_REG CCR, CNDTR, CPAR, CMAR, RESERVED;
} adccap_g4_dma_ch_t;
typedef struct {
    ADCCAP_REG ISR, IFCR;
    adccap_g4_dma_ch_t CH[8];
} adccap_g4_dma_t;

#define ADCCAP_G4_RCC_BASE 0x40021000u
#define ADCCAP_G4_ADC1_BASE 0x50000000u
#define ADCCAP_G4_ADC2_BASE 0x50000100u
#define ADCCAP_G4_ADC12_COMMON_BASE 0x50000300u
#define ADCCAP_G4_DMA2_BASE 0x40020400u
#define ADCCAP_G4_DMAMUX1_BASE 0x40020800u  /* channel n's CCR at 4 n */
#define ADCCAP_G4_GPIOA_BASE 0x48000000u

#define ADCCAP_G4_RCC ADCCAP_PERIPH(adccap_g4_rcc_t, ADCCAP_G4_RCC_BASE)
#define ADCCAP_G4_ADC1 ADCCAP_PERIPH(adccap_g4_adc_t, ADCCAP_G4_ADC1_BASE)
#define ADCCAP_G4_ADC2 ADCCAP_PERIPH(adccap_g4_adc_t, ADCCAP_G4_ADC2_BASE)
#define ADCCAP_G4_ADC12_COMMON ADCCAP_PERIPH(adccap_g4_adc_common_t, ADCCAP_G4_ADC12_COMMON_BASE)
#define ADCCAP_G4_DMA2 ADCCAP_PERIPH(adccap_g4_dma_t, ADCCAP_G4_DMA2_BASE)
#define ADCCAP_G4_DMAMUX1 ADCCAP_PERIPH(ADCCAP_REG, ADCCAP_G4_DMAMUX1_BASE)
#define ADCCAP_G4_TIM2 ADCCAP_PERIPH(adccap_tim_t, ADCCAP_TIM2_BASE)
#define ADCCAP_G4_GPIO(port) \
    ADCCAP_PERIPH(adccap_gpio_t, ADCCAP_G4_GPIOA_BASE + ADCCAP_GPIO_STRIDE * (port))

#define ADCCAP_G4_RCC_CFGR_PPRE1(cfgr) (((cfgr) >> 8) & 0x7u)
#define ADCCAP_G4_RCC_AHB1ENR_DMA2EN (1u << 1)
#define ADCCAP_G4_RCC_AHB1ENR_DMAMUX1EN (1u << 2)
#define ADCCAP_G4_RCC_AHB2ENR_ADC12EN (1u << 13)
#define ADCCAP_G4_RCC_APB1ENR1_TIM2EN (1u << 0)

#define ADCCAP_G4_ADC_ISR_ADRDY (1u << 0)
#define ADCCAP_G4_ADC_ISR_EOC (1u << 2)
#define ADCCAP_G4_ADC_ISR_EOS (1u << 3)
#define ADCCAP_G4_ADC_ISR_OVR (1u << 4)
#define ADCCAP_G4_ADC_CR_ADEN (1u << 0)
#define ADCCAP_G4_ADC_CR_ADDIS (1u << 1)
#define ADCCAP_G4_ADC_CR_ADSTART (1u << 2)
#define ADCCAP_G4_ADC_CR_ADSTP (1u << 4)
#define ADCCAP_G4_ADC_CR_ADVREGEN (1u << 28)
#define ADCCAP_G4_ADC_CR_DEEPPWD (1u << 29)
#define ADCCAP_G4_ADC_CR_ADCAL (1u << 31)
#define ADCCAP_G4_ADC_CFGR_DMAEN (1u << 0)
#define ADCCAP_G4_ADC_CFGR_RES_8BIT (0x2u << 3)
#define ADCCAP_G4_ADC_CFGR_EXTSEL_TIM2_TRGO (11u << 5)
#define ADCCAP_G4_ADC_CFGR_EXTEN_RISING (0x1u << 10)
#define ADCCAP_G4_ADC_CFGR_JQDIS (1u << 31)
#define ADCCAP_G4_ADC_SQR1_SQ1(ch) ((uint32_t)(ch) << 6)
#define ADCCAP_G4_ADC_CCR_CKMODE_HCLK_DIV4 (0x3u << 16)
#define ADCCAP_G4_ADC_CCR_CKMODE_MASK (0x3u << 16)
#define ADCCAP_G4_ADC_CCR_PRESC_MASK (0xFu << 18)
#define ADCCAP_G4_ADC_CCR_DUAL_MASK 0x1Fu
#define ADCCAP_G4_T_ADCVREG_STUP_US 20u

#define ADCCAP_G4_DMA_CONTROLLER 1u                    /* dma.h numbering: 0 = DMA1, 1 = DMA2 */
#define ADCCAP_G4_DMA_CHANNEL 5u                       /* DMA2 channel 5 (dma.h stream 4) */
#define ADCCAP_G4_DMAMUX_CHANNEL (8u + ADCCAP_G4_DMA_CHANNEL - 1u)  /* DMA2 channels follow DMA1's 8 */
#define ADCCAP_G4_DMAMUX_REQ_ADC1 5u
#define ADCCAP_G4_DMA_CCR_EN (1u << 0)
#define ADCCAP_G4_DMA_CCR_MINC (1u << 7)
#define ADCCAP_G4_DMA_CCR_PSIZE_16 (0x1u << 8)
#define ADCCAP_G4_DMA_CCR_PL_VERY_HIGH (0x3u << 12)
#define ADCCAP_G4_DMA_FLAGS(ch) (0xFu << (4u * ((ch) - 1u)))
#define ADCCAP_G4_DMA_TEIF(ch) (0x8u << (4u * ((ch) - 1u)))

/* 8-bit conversion: 8.5 ADC cycles of successive approximation (RM0440 ADC timings). */
#define ADCCAP_G4_SAR_8BIT_HALF 17u

/* ADCCAP_OK, or why the ADC could not be set up. delay_us: a microsecond busy-wait. */
adccap_err_t adccap_g4_init(adccap_dev_t *dev, const adccap_pin_t *pin, uint32_t hclk_hz,
                            void (*delay_us)(uint32_t));
/* Clock tree as configured: TIM2 from APB1, ADC at HCLK/4; picks the sample time. */
adccap_err_t adccap_g4_clocks(adccap_dev_t *dev, uint32_t hclk_hz);
extern const adccap_hw_t adccap_g4_hw_template;  /* ctx: an adccap_dev_t */

#endif
